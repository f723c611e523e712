"""Summaries and paired comparisons of the three assistance modes.

The three modes of one (user, task, episode) share a seed (:mod:`.design`), so each
comparison is paired on (user, episode) within a task:

* continuous measures and counts (time, tracking error, effort, collision events):
  Wilcoxon signed-rank test on the paired differences (``zero_method="zsplit"``, which
  keeps tied pairs in the count), with the matched-pairs rank-biserial correlation as
  effect size;
* binary measures (collided, success): exact McNemar test (a binomial test on the
  discordant pairs), with the difference of proportions as effect size.

Every comparison also gets a 95 % percentile-bootstrap interval of the mean difference
(b − a), and Holm-adjusted p-values over the three comparisons of each task × measure.
Pairs from the same user are not independent; with four users a cluster bootstrap would
be meaningless, so the intervals treat pairs as independent and say so. Beside them,
``mixed_models`` holds the mode effects of a linear mixed model with a random intercept
per user (:mod:`.mixed`), which does respect the repeated measures.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy import stats as sps

from pvf_gym.benchmark.mixed import mixed_models
from pvf_gym.control import ASSISTANCE_MODES

BINARY = ("collided", "success")
CONTINUOUS = ("time_s", "tracking_error_cm", "max_error_cm", "effort_Ns", "n_collisions")
COMPARISONS = (("none", "single"), ("none", "multi"), ("single", "multi"))
STATS_FORMAT_VERSION = 1


def _values(rows: Sequence[dict[str, Any]], measure: str) -> np.ndarray:
    return np.array([float(r[measure]) for r in rows], dtype=np.float64)


def summarise(rows: Sequence[dict[str, Any]], tasks: Sequence[str] | None = None) -> dict[str, Any]:
    """Mean, std (ddof=1 when n > 1) and n of every measure per task × mode, plus rates.

    Tasks come in the order of ``tasks`` (the design's), else of their first row.
    """
    groups: dict[str, dict[str, Any]] = {}
    for task in task_order(rows, tasks):
        groups[task] = {}
        for mode in [m for m in ASSISTANCE_MODES if any(r["mode"] == m for r in rows)]:
            sel = [r for r in rows if r["task"] == task and r["mode"] == mode]
            if not sel:
                continue
            entry: dict[str, Any] = {}
            for measure in (*CONTINUOUS, *BINARY):
                entry[measure] = _describe(_values(sel, measure))
            recog = [r["recognition_s"] for r in sel if r["recognition_s"] is not None]
            entry["recognition_s"] = _describe(np.array(recog, dtype=np.float64))
            entry["recognised_fraction"] = len(recog) / len(sel) if mode == "multi" else None
            entry["collision_rate"] = float(np.mean(_values(sel, "collided")))
            entry["success_rate"] = float(np.mean(_values(sel, "success")))
            groups[task][mode] = entry
    return {"format_version": STATS_FORMAT_VERSION, "groups": groups}


def _describe(x: np.ndarray) -> dict[str, Any]:
    if x.size == 0:
        return {"mean": None, "std": None, "n": 0}
    return {
        "mean": float(x.mean()),
        "std": float(x.std(ddof=1)) if x.size > 1 else 0.0,
        "n": int(x.size),
    }


def task_order(rows: Sequence[dict[str, Any]], tasks: Sequence[str] | None = None) -> list[str]:
    """The tasks present in ``rows``: in the order of ``tasks`` first, then of first appearance."""
    present = list(dict.fromkeys(r["task"] for r in rows))
    first = [t for t in (tasks or ()) if t in present]
    return first + [t for t in present if t not in first]


def bootstrap_ci(
    d: np.ndarray, rng: np.random.Generator, n_boot: int = 5000
) -> tuple[float, float]:
    """95 % percentile-bootstrap interval of the mean of ``d``."""
    if d.size == 0:
        return (float("nan"), float("nan"))
    idx = rng.integers(0, d.size, size=(n_boot, d.size))
    means = d[idx].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(lo), float(hi)


def rank_biserial(d: np.ndarray) -> float:
    """Matched-pairs rank-biserial correlation: (R+ − R−)/(R+ + R−) over non-zero differences."""
    nz = d[d != 0.0]
    if nz.size == 0:
        return 0.0
    ranks = sps.rankdata(np.abs(nz))
    plus, minus = ranks[nz > 0].sum(), ranks[nz < 0].sum()
    return float((plus - minus) / (plus + minus))


def paired_test(a: np.ndarray, b: np.ndarray, binary: bool) -> dict[str, Any]:
    """The test of this module's docstring on paired samples ``a`` and ``b``."""
    d = b - a
    if binary:
        n01 = int(np.sum((a == 0) & (b == 1)))
        n10 = int(np.sum((a == 1) & (b == 0)))
        p = 1.0 if n01 + n10 == 0 else float(sps.binomtest(n01, n01 + n10, 0.5).pvalue)
        return {"test": "exact McNemar", "statistic": float(min(n01, n10)), "p_value": p,
                "discordant": [n01, n10], "effect_size": {"difference_of_proportions": float(d.mean())}}  # fmt: skip
    if np.all(d == 0.0):
        return {"test": "Wilcoxon signed-rank", "statistic": 0.0, "p_value": 1.0,
                "note": "all paired differences are zero", "effect_size": {"rank_biserial": 0.0}}  # fmt: skip
    res = sps.wilcoxon(b, a, zero_method="zsplit")
    return {"test": "Wilcoxon signed-rank", "statistic": float(res.statistic), "p_value": float(res.pvalue),
            "effect_size": {"rank_biserial": rank_biserial(d)}}  # fmt: skip


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values, in the input order."""
    p = np.asarray(p_values, dtype=np.float64)
    order = np.argsort(p)
    adjusted = np.empty_like(p)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (p.size - rank) * p[i]))
        adjusted[i] = running
    return adjusted.tolist()


def compare(
    rows: Sequence[dict[str, Any]], seed: int = 0, tasks: Sequence[str] | None = None
) -> dict[str, Any]:
    """Paired comparisons none/single, none/multi, single/multi per task and measure."""
    rng = np.random.default_rng(seed)
    index = {(r["user"], r["task"], r["mode"], r["episode"]): r for r in rows}
    out = []
    for task in task_order(rows, tasks):
        pairs_keys = sorted({(r["user"], r["episode"]) for r in rows if r["task"] == task})
        for measure in (*CONTINUOUS, *BINARY):
            family = []
            for a_mode, b_mode in COMPARISONS:
                keys = [k for k in pairs_keys
                        if (k[0], task, a_mode, k[1]) in index and (k[0], task, b_mode, k[1]) in index]  # fmt: skip
                if len(keys) < 2:
                    continue
                a = np.array([float(index[(u, task, a_mode, e)][measure]) for u, e in keys])
                b = np.array([float(index[(u, task, b_mode, e)][measure]) for u, e in keys])
                entry = {"task": task, "measure": measure, "a": a_mode, "b": b_mode,
                         "n_pairs": len(keys), "mean_a": float(a.mean()), "mean_b": float(b.mean()),
                         "mean_diff": float((b - a).mean()), "ci95_mean_diff": list(bootstrap_ci(b - a, rng)),
                         **paired_test(a, b, measure in BINARY)}  # fmt: skip
                family.append(entry)
            for entry, p in zip(family, holm([e["p_value"] for e in family]), strict=True):
                entry["p_holm"] = p
            out.extend(family)
    return {
        "format_version": STATS_FORMAT_VERSION,
        "pairing": "same user, task and episode seed across modes",
        "ci": "95% percentile bootstrap of the mean difference (b - a), pairs resampled as independent",
        "multiple_comparisons": "Holm over the three comparisons of each task x measure",
        "comparisons": out,
        "mixed_models": mixed_models(rows, task_order(rows, tasks)),
    }
