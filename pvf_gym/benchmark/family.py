"""A family of generated scenes as one design factor: ``pvf benchmark --scene-seeds``.

``--scene-seeds 0-19`` runs the benchmark's design once per scene seed of a family env
(``pvf_gym/Shelves-v0``; ``pvf_gym.SCENE_FAMILIES``), each into
``<run>/scene_seed-<k>/`` with ``scene_seed=k`` among its env kwargs (so in its
``design.json``), and the same users, tasks, modes, episodes and episode seeds in every
scene: the scenes are paired on seeds. :func:`write_family` then joins them:

* ``episodes.csv``: every scene's rows, ``scene_seed`` as the first column;
* ``design.json``: the env id, the scene seeds, the other env kwargs, each scene's folder;
* ``family.md`` / ``family.json``: per arm (a mode, or "multi" with a method) the pooled
  measures and each scene's success, and a mixed model per measure with the scene as a
  random factor, ``y ~ arm + (1 | scene_seed)`` (statsmodels' MixedLM, REML, reference
  "single"): the arms' effects over the family, not over one scene's accidents; and, with
  several methods, every pair of methods compared in "multi" over all scenes at once
  (:func:`family_methods`), paired on (scene, user, task, episode).
"""

from __future__ import annotations

import csv
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pvf_gym.benchmark.leaderboard import method_comparison_markdown
from pvf_gym.benchmark.measures import COLUMNS
from pvf_gym.benchmark.mixed import not_estimable
from pvf_gym.benchmark.results import read_episodes
from pvf_gym.benchmark.stats import compare_methods, methods_in
from pvf_gym.files import atomic_write, write_json_atomic

SCENE_SEED_FORMS = "N, A-B (A <= B) or A,B,C"
"""The valid forms of ``--scene-seeds``, as errors name them."""
FAMILY_MEASURES = ("success", "tracking_error_cm", "effort_Ns", "time_s")
"""The measures of the family's mixed models and table."""
REFERENCE = "single"
"""The arm the mixed models compare every other arm with: the intended guide alone."""


def scene_seeds_range() -> tuple[int, int]:
    """The valid scene seeds, inclusive (:data:`pvf_gym.scene.family.SCENE_SEEDS`)."""
    from pvf_gym.scene.family import SCENE_SEEDS

    return SCENE_SEEDS


def parse_scene_seeds(text: str) -> tuple[int, ...]:
    """``--scene-seeds``: ``N``, ``A-B`` or ``A,B,C`` as the seeds; a ValueError names the value."""
    lo, hi = scene_seeds_range()
    valid = f"valid forms: {SCENE_SEED_FORMS}, of integers in [{lo}, {hi}]"

    def bad(why: str) -> ValueError:
        return ValueError(f"--scene-seeds {text!r}: {why}; {valid}")

    def number(token: str) -> int:
        token = token.strip()
        if not token.isdigit():
            raise bad(f"{token!r} is not a non-negative integer")
        value = int(token)
        if value > hi:
            raise bad(f"{value} is beyond {hi}")
        return value

    text = str(text)
    if "," in text:
        seeds = tuple(number(t) for t in text.split(","))
    elif "-" in text.strip()[1:]:
        a, _, b = text.strip().partition("-")
        first, last = number(a), number(b)
        if first > last:
            raise bad(f"the range runs backwards ({first} > {last})")
        seeds = tuple(range(first, last + 1))
    else:
        seeds = (number(text),)
    if len(set(seeds)) != len(seeds):
        raise bad("a seed is repeated")
    return seeds


def seed_folders(out: Path, seeds: Sequence[int]) -> dict[int, Path]:
    """Each scene seed's run folder below a family's folder ``out``."""
    return {k: out / f"scene_seed-{k}" for k in seeds}


def arm_of(row: Mapping[str, Any]) -> str:
    """A row's arm: its mode, or ``multi:<method>`` in "multi"."""
    return f"multi:{row['method']}" if row["mode"] == "multi" else str(row["mode"])


def family_rows(folders: Mapping[int, Path]) -> list[dict[str, Any]]:
    """Every scene's typed rows (:func:`read_episodes`) with its ``scene_seed``."""
    rows = []
    for seed, folder in folders.items():
        rows += [{"scene_seed": seed, **r} for r in read_episodes(folder / "episodes.csv")]
    return rows


def write_episodes(path: Path, folders: Mapping[int, Path]) -> None:
    """The scenes' ``episodes.csv`` rows, as written, under ``scene_seed, <columns>``."""
    with atomic_write(path) as out:
        out.write(",".join(("scene_seed", *COLUMNS)) + "\n")
        for seed, folder in folders.items():
            with open(folder / "episodes.csv", encoding="utf-8", newline="") as fh:
                for row in csv.reader(fh):
                    if row and row[0] != COLUMNS[0]:
                        out.write(",".join([str(seed), *row]) + "\n")


def _value(row: Mapping[str, Any], measure: str) -> float:
    return float(row[measure])


def fit_family(rows: Sequence[Mapping[str, Any]], measure: str) -> dict[str, Any]:
    """``measure ~ arm + (1 | scene_seed)`` against :data:`REFERENCE`, or why it is not estimable."""
    import pandas as pd
    from statsmodels.regression.mixed_linear_model import MixedLM

    scenes = sorted({r["scene_seed"] for r in rows})
    arms = sorted({arm_of(r) for r in rows})
    if len(scenes) < 2:
        return not_estimable(f"{len(scenes)} scene: a random intercept per scene needs at least 2")
    if REFERENCE not in arms or len(arms) < 2:
        return not_estimable(f"no {REFERENCE!r} arm and another to compare it with")
    y = np.array([_value(r, measure) for r in rows])
    if np.ptp(y) == 0.0:
        return not_estimable(f"zero variance: every episode has {measure} = {y[0]:g}")
    frame = pd.DataFrame({"y": y, "arm": [arm_of(r) for r in rows],
                          "scene": [r["scene_seed"] for r in rows]})  # fmt: skip
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            model = MixedLM.from_formula(f"y ~ C(arm, Treatment({REFERENCE!r}))", data=frame,
                                         groups=frame["scene"])  # fmt: skip
            # Powell first: with few scenes L-BFGS met a singular matrix at the variance's
            # boundary (statsmodels moves to the next method on non-convergence only).
            result = model.fit(reml=True, method=["powell", "lbfgs"])
        except (np.linalg.LinAlgError, ValueError) as exc:
            return not_estimable(f"fit failed: {' '.join(str(exc).split())}")
    if not result.converged:
        return not_estimable("did not converge")
    notes = sorted({"scene variance on the boundary (0): the scenes do not differ"
                    for w in caught if "boundary" in str(w.message)})  # fmt: skip
    ci = result.conf_int(alpha=0.05)
    effects = {}
    for arm in arms:
        term = f"C(arm, Treatment({REFERENCE!r}))[T.{arm}]"
        if arm == REFERENCE or term not in result.params:
            continue
        lo, hi = ci.loc[term]
        effects[arm] = {"estimate": float(result.params[term]), "se": float(result.bse[term]),
                        "ci95": [float(lo), float(hi)], "p_value": float(result.pvalues[term])}  # fmt: skip
    return {"estimable": True, "n": int(y.size), "n_scenes": len(scenes),
            "scene_variance": float(np.asarray(result.cov_re)[0, 0]), "effects": effects,
            "notes": notes}  # fmt: skip


def summarise_family(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Per arm: episodes, the pooled means of :data:`FAMILY_MEASURES`, each scene's success."""
    arms: dict[str, Any] = {}
    for arm in sorted({arm_of(r) for r in rows}, key=_arm_order):
        sel = [r for r in rows if arm_of(r) == arm]
        per_scene = {}
        for seed in sorted({r["scene_seed"] for r in sel}):
            mine = [r for r in sel if r["scene_seed"] == seed]
            per_scene[str(seed)] = float(np.mean([r["success"] for r in mine]))
        arms[arm] = {"n": len(sel), **{m: float(np.mean([_value(r, m) for r in sel]))
                                       for m in FAMILY_MEASURES}, "success_by_scene": per_scene}  # fmt: skip
    return arms


POOLED_TASK = "all scenes"
"""The task label of the family's pooled method comparison."""


def family_methods(rows: Sequence[Mapping[str, Any]], seed: int = 0) -> dict[str, Any] | None:
    """Every pair of methods in "multi" over the whole family (None with fewer than two).

    The benchmark's own paired comparison (:func:`pvf_gym.benchmark.stats.compare_methods`:
    Wilcoxon signed-rank or McNemar, a bootstrap CI of the mean difference, Holm over the
    pairs) on one pooled task: a pair is one (scene, user, task, episode) under two
    methods, which share its seed, so scenes, people and tasks are paired, not pooled apart.
    """
    pooled = [{**r, "user": f"{r['scene_seed']}/{r['user']}/{r['task']}", "task": POOLED_TASK}
              for r in rows if r["mode"] == "multi"]  # fmt: skip
    if len(methods_in(pooled)) < 2:
        return None
    return compare_methods(pooled, seed=seed)


def _arm_order(arm: str) -> tuple[int, str]:
    order = {"none": 0, "single": 1}
    return (order.get(arm, 2), arm)


def family_markdown(
    env_id: str, summary: Mapping[str, Any], models: Mapping[str, Any], command: str | None,
    methods: Mapping[str, Any] | None = None,
) -> str:  # fmt: skip
    """``family.md``: the pooled table, each scene's success, the mixed models, and the
    methods' pairwise comparison over all scenes when there are several methods."""
    arms = list(summary)
    seeds = sorted({int(s) for a in summary.values() for s in a["success_by_scene"]})
    lines = [f"# {env_id}: {len(seeds)} scenes (scene_seed {_seed_text(seeds)})", ""]
    if command:
        lines += [f"`{command}`", ""]
    lines += ["| arm | episodes | success | time (s) | error (cm) | effort (N·s) |",
              "|---|---|---|---|---|---|"]  # fmt: skip
    for arm, s in summary.items():
        lines.append(f"| {arm} | {s['n']} | {100 * s['success']:.0f} % | {s['time_s']:.2f} | "
                     f"{s['tracking_error_cm']:.2f} | {s['effort_Ns']:.1f} |")  # fmt: skip
    lines += ["", "Success per scene:", "", "| scene_seed | " + " | ".join(arms) + " |",
              "|---" * (len(arms) + 1) + "|"]  # fmt: skip
    for seed in seeds:
        cells = [f"{100 * summary[a]['success_by_scene'][str(seed)]:.0f} %"
                 if str(seed) in summary[a]["success_by_scene"] else "–" for a in arms]  # fmt: skip
        lines.append(f"| {seed} | " + " | ".join(cells) + " |")
    lines += ["", f"Mixed models, y ~ arm + (1 | scene_seed), against {REFERENCE!r} "
              "(estimate [95 % CI], p):", ""]  # fmt: skip
    for measure, fit in models.items():
        if not fit["estimable"]:
            lines.append(f"- {measure}: not estimable ({fit['reason']})")
            continue
        parts = [f"{arm} {e['estimate']:+.3g} [{e['ci95'][0]:+.3g}, {e['ci95'][1]:+.3g}], "
                 f"p = {e['p_value']:.3g}" for arm, e in fit["effects"].items()]  # fmt: skip
        note = f" ({'; '.join(fit['notes'])})" if fit["notes"] else ""
        lines.append(f"- {measure}: " + "; ".join(parts) + note)
    if methods is not None:
        lines += ["", "#" + method_comparison_markdown(methods).rstrip()]
    return "\n".join(lines) + "\n"


def _seed_text(seeds: Sequence[int]) -> str:
    """``0-19`` for a run of consecutive seeds, else ``0,3,7``."""
    if len(seeds) > 1 and list(seeds) == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}-{seeds[-1]}"
    return ",".join(str(s) for s in seeds)


def write_family(
    out: Path,
    folders: Mapping[int, Path],
    env_id: str,
    env_kwargs: Mapping[str, Any],
    command: str | None = None,
) -> str:
    """Join the scenes' runs in ``out`` (module docstring); returns ``family.md``'s text.

    ``env_kwargs``: the run's env kwargs but the scene seed (each scene's ``design.json`` has
    its own).
    """
    write_episodes(out / "episodes.csv", folders)
    write_json_atomic(out / "design.json", {
        "env_id": env_id, "scene_seeds": list(folders), "command": command,
        "env_kwargs": dict(env_kwargs),
        "scene_folders": {str(k): str(f.relative_to(out)) for k, f in folders.items()},
    })  # fmt: skip
    rows = family_rows(folders)
    summary = summarise_family(rows)
    models = {m: fit_family(rows, m) for m in FAMILY_MEASURES}
    methods = family_methods(rows)
    write_json_atomic(out / "family.json", {"env_id": env_id, "arms": summary, "mixed_models": models,
                                            "model": "y ~ arm + (1 | scene_seed), MixedLM, REML",
                                            "methods_pairwise": methods})  # fmt: skip
    markdown = family_markdown(env_id, summary, models, command, methods)
    with atomic_write(out / "family.md") as fh:
        fh.write(markdown)
    return markdown
