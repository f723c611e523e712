"""Batch-learned vs grown guide library on the same demos: guides, purity, RMSE, wall time.

The batch library is ``learn_library`` on all demos at once; each grown library is
``grow_library`` fed the same demos one at a time, in an order shuffled by a seed. For both:

* **guides** and **purity** of the demo-to-guide assignment against the demo set's tasks;
* **LOO RMSE** per task's guide (mm): leave-one-demo-out reproduction error at the chosen
  K, at most 4 held-out demos spread evenly (the batch value is the one ``pvf guides
  learn`` prints; the grown one is computed the same way on the guide's stored demos);
* **fit RMSE** (mm): every demo aligned by DTW to its guide's final GMR mean, RMS distance
  of its samples to the mean at their phases, averaged over demos; one measure for both
  libraries, independent of how each defined its phases;
* **time**: wall time of the learning or of all the additions.

Run: ``.venv/bin/python scripts/compare_grown_library.py [--demos FILE] [--shuffles N]``.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from pvf_gym.guides import GuideLibrary, cluster_purity, gmr_reference, learn_library  # noqa: E402
from pvf_gym.guides.fitting import loo_folds  # noqa: E402
from pvf_gym.guides.grow import REFERENCE_SAMPLES, grow_library, loo_rmse  # noqa: E402
from pvf_gym.guides.learn import dtw_phase  # noqa: E402
from pvf_gym.paths import asset_path  # noqa: E402

FloatArray = NDArray[np.float64]


def fit_rmse_mm(library: GuideLibrary, demos: list[FloatArray], guide_of: list[int]) -> float:
    """Mean over demos of the RMS distance (mm) to their guide's mean at the DTW phases."""
    grid = np.linspace(0.0, 1.0, REFERENCE_SAMPLES)
    errs = []
    for demo, g in zip(demos, guide_of, strict=True):
        gmm = library.gmms[g]
        ref, _, _ = gmr_reference(gmm, grid, library.phase_var_floor)
        ph = dtw_phase(np.ascontiguousarray(ref), demo, grid)
        mu, _, _ = gmr_reference(gmm, ph, library.phase_var_floor)
        errs.append(math.sqrt(float(np.mean(np.sum((mu - demo) ** 2, axis=1)))))
    return 1e3 * float(np.mean(errs))


def majority_task(guide_of: list[int], tasks: list[str], g: int) -> str:
    """The task most of guide g's demos show (for labelling its column)."""
    mine = [t for gi, t in zip(guide_of, tasks, strict=True) if gi == g]
    return max(sorted(set(mine)), key=mine.count) if mine else "?"


def row(
    label: str,
    library: GuideLibrary,
    loo_mm: list[float],
    demos: list[FloatArray],
    guide_of: list[int],
    tasks: list[str],
    seconds: float,
) -> str:
    """One markdown table row."""
    by_task = {majority_task(guide_of, tasks, g): v for g, v in enumerate(loo_mm)}
    loo_text = " / ".join(
        f"{by_task[t]:.1f}" if t in by_task else "–" for t in sorted(set(tasks), reverse=True)
    )
    return (
        f"| {label} | {len(library)} | {cluster_purity(guide_of, tasks):.2f} | {loo_text} | "
        f"{fit_rmse_mm(library, demos, guide_of):.1f} | {seconds:.1f} |"
    )


def main() -> None:
    """Learn once, grow from a few shuffles, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--demos", type=Path, default=asset_path("cupboard_demos.npz"))
    parser.add_argument("--shuffles", type=int, default=5, help="shuffled orders (seeds 0..)")
    args = parser.parse_args()
    from pvf_gym.guides import load_demos

    demoset = load_demos(args.demos)
    if demoset.tasks is None:
        raise SystemExit(f"{args.demos}: the demo set has no task labels to measure purity")
    demos, tasks = demoset.trajectories, demoset.tasks
    order_of_tasks = " / ".join(sorted(set(tasks), reverse=True))
    print(f"{len(demos)} demos from {args.demos}")
    print(
        f"| library | guides | purity | LOO RMSE {order_of_tasks} (mm) | fit RMSE (mm) | time (s) |"
    )
    print("|---|---|---|---|---|---|")

    start = time.perf_counter()
    batch, labels = learn_library(demos, seed=0)
    seconds = time.perf_counter() - start
    diag = batch.metadata["diagnostics"]["guides"]
    loo = [float(g["loo_rmse_mm_chosen"] or math.nan) for g in diag]
    print(row("batch (`learn_library`)", batch, loo, demos, labels.tolist(), tasks, seconds))

    for shuffle in range(args.shuffles):
        order = np.random.default_rng(shuffle).permutation(len(demos))
        fed = [demos[i] for i in order]
        fed_tasks = [tasks[i] for i in order]
        start = time.perf_counter()
        grown, reports = grow_library(fed, seed=0)
        seconds = time.perf_counter() - start
        guide_of = [grown.names.index(r.guide) for r in reports]
        loo = []
        for gmm, training in zip(grown.gmms, grown.training, strict=True):
            n = len(training)
            if n < 2:
                loo.append(math.nan)
                continue
            folds = loo_folds(n)  # the same held-out demos as the batch library's
            loo.append(1e3 * loo_rmse(training, gmm.n_components, folds))
        label = f"grown, shuffle {shuffle}"
        print(row(label, grown, loo, fed, guide_of, fed_tasks, seconds))


if __name__ == "__main__":
    main()
